"""What is measured of fronts and told of samples: indicators, statistics, tests, plots."""
