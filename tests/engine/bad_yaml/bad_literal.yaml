# expect: expected one of 'ones', 'arange', got 'zeros'
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    params:
      mode: zeros
