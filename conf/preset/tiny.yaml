# @package _global_
# Tests: the whole DAG in seconds. Same code paths, tiny sizes.
roads:
  asphalt: {length_m: 40.0}
  cement: {length_m: 40.0}
  gravel: {length_m: 30.0}
  pebble: {length_m: 20.0}
simulation:
  settle_s: 0.5
  welch_segment_s: 0.5
damper_test:
  frequencies_hz: [1.0]
ga:
  population: 12
  generations: 4
  elites: 2
