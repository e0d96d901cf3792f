# expect: stage 'src': unknown key 'param'
# expect: did you mean 'params'?
# line: 8
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    param: {n: 3}
