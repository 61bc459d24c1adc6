"""Lead-speed predictors: constant velocity, constant acceleration, GRU-ED, oracle.

Each predictor takes the lead car's feature history (speed [m/s], acceleration
[m/s^2], distance to the next signal [m]) sampled at 10 Hz over Th seconds and
returns its speed over the next Tp seconds. Imports only numpy and torch.
"""
