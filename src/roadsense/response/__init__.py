"""Road recognition from the car's own response: simulated sensor signals, their features, the recognisers."""
