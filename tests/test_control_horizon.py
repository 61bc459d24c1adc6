"""The short-term horizon's extent (ecotai.control.horizon): each rule alone, then together."""

from ecotai.control.horizon import cut_end, least_end, nominal_end


def test_nominal_length_counts_the_partial_first_stage():
    # from the ego's position: the partial first stage plus 29 whole ones
    assert nominal_end(10, False, 30, 500, set(), ()) == 39
    # snapped onto boundary 10: 30 whole stages
    assert nominal_end(10, True, 30, 500, set(), ()) == 40
    # never past the route's last boundary
    assert nominal_end(10, True, 30, 25, set(), ()) == 25


def test_a_nominal_end_on_a_line_takes_one_stage_more():
    assert nominal_end(10, True, 30, 500, {40}, ()) == 41
    # not past the route's end, and not onto another line or a served stop
    assert nominal_end(10, True, 30, 40, {40}, ()) == 40
    assert nominal_end(10, True, 30, 500, {40, 41}, ()) == 40
    assert nominal_end(10, True, 30, 500, {40}, (41,)) == 40


def test_the_lead_cuts_the_end_and_a_cut_never_ends_on_a_line_or_a_served_stop():
    assert cut_end(40, 10, True, set(), (), None) == 40
    assert cut_end(40, 10, True, set(), (), 25) == 25
    assert cut_end(40, 10, True, set(), (), 60) == 40      # a reach beyond the end changes nothing
    assert cut_end(40, 10, True, {25}, (), 25) == 24       # cut onto a line: one boundary back
    assert cut_end(40, 10, True, set(), (25,), 25) == 24   # cut onto a served stop: one back
    assert cut_end(40, 10, True, {24}, (25,), 25) == 23    # both rules, in order
    # an end that rule 2 left on a line (the next boundary was a line too) moves back as well
    assert cut_end(nominal_end(10, True, 30, 500, {40, 41}, ()), 10, True, {40, 41}, ()) == 39


def test_an_end_that_leaves_no_stage_is_none():
    assert least_end(10, True) == 11 and least_end(10, False) == 10
    # snapped onto 10: one whole stage is the least; from the ego, the partial stage to 10 is one
    assert cut_end(40, 10, True, set(), (), 10) is None
    assert cut_end(40, 10, True, set(), (), 11) == 11
    assert cut_end(40, 10, False, set(), (), 10) == 10
    assert cut_end(40, 10, False, set(), (), 9) is None
    # a line on the least end stays (moving back would leave no stage)
    assert cut_end(40, 10, True, {11}, (), 11) == 11
    # a served stop on the first boundary ahead stays the end when nothing else is left
    assert cut_end(40, 10, False, set(), (10,), 10) == 10
