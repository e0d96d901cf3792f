# expect: unknown input port 'xx'
# expect: did you mean 'x'?
# line: 10
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source}
  scale:
    uses: toy/scale
    inputs: {x: src,
             xx: src}
