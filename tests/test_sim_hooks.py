"""The recording hook passes the controller's safe-gap rule to the step logger."""

from __future__ import annotations

from types import SimpleNamespace

from ecotai.control.safety import GapParams
from ecotai.scenario import load_scenario
from ecotai.sim.hooks import RunLog


class _CaptureLogger:
    def __init__(self):
        self.kwargs = None

    def start(self, settings, **kwargs):
        self.settings = settings
        self.kwargs = kwargs

    def step(self, *a, **k):  # pragma: no cover - not called here
        pass

    def finish(self, summary):  # pragma: no cover - not called here
        pass


def _start(controller):
    logger = _CaptureLogger()
    log = RunLog(logger)
    log.start(load_scenario("route19"), controller, 0, SimpleNamespace(cache_key="k"))
    return logger


def test_controller_gap_rule_reaches_the_logger():
    gap = GapParams(d0_m=4.0)
    ctrl = SimpleNamespace(name="eco", predictor="cv", settings=SimpleNamespace(gap=gap))
    logger = _start(ctrl)
    assert logger.kwargs["safe_gap"] is gap
    assert logger.settings["controller"] == "eco"
    # the rule the recording will use is the controller's, not the default
    assert gap.safe_gap_m(10.0, 10.0) != GapParams().safe_gap_m(10.0, 10.0)


def test_controller_without_gap_rule_gets_the_default():
    logger = _start(SimpleNamespace(name="baseline", predictor=None))
    assert logger.kwargs["safe_gap"] is None
