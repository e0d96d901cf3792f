# expect: write it without the '.0'
# line: 6
plugin_paths: [../toys/kf_toys]
stages:
  src:
    params: {n: 4.0}
    uses: toy/source
