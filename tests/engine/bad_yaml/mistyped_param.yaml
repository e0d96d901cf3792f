# expect: parameter 'n': expected an integer, got 'five'
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    params:
      n: five
