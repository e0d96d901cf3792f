# expect: stage 'numbers' (typed/make): parameter 'gain' = 0.0 is out of range: it must be in (0, 10]
# expect: use a value in (0, 10] (default 1.0)
# expect: parameter 'n' = 0 is out of range: it must be >= 1
# line: 7
plugin_paths: [../toys/kf_typed]
stages:
  numbers: {uses: typed/make, params: {gain: 0, n: 0}}
