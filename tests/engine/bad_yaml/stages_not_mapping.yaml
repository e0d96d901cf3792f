# expect: 'stages' must be a non-empty mapping
# line: 4
plugin_paths: [../toys/kf_toys]
stages: [src, scale]
