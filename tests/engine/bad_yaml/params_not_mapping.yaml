# expect: stage 'src': 'params' must be a mapping
# line: 7
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    params: [1, 2]
