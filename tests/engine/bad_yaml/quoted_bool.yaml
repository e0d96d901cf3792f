# expect: parameter 'fail': expected true or false, got 'yes'
# line: 9
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  f:
    uses: toy/fail
    inputs: {x: src}
    params: {fail: "yes"}
