# expect: duplicate key 'n' (first defined on line 8)
# line: 9
plugin_paths: [../toys/kf_toys]
stages:
  src:
    uses: toy/source
    params:
      n: 3
      n: 4
