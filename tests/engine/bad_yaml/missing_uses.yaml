# expect: stage 'src' has no 'uses:'
# line: 5
plugin_paths: [../toys/kf_toys]
stages:
  src:
    params: {n: 3}
