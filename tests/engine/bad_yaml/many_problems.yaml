# Every problem is reported at once, each with its line.
# expect: 3 problems in the pipeline
# expect: many_problems.yaml:8: stage 'src' (toy/source): parameter 'n': expected an integer
# expect: many_problems.yaml:9: stage 'scale': unknown plugin 'toy/scael'
# expect: many_problems.yaml:11: stage 'ev': input 'x' refers to unknown stage 'scael'
plugin_paths: [../toys/kf_toys]
stages:
  src: {uses: toy/source, params: {n: "4"}}
  scale: {uses: toy/scael, inputs: {x: src}}
  ev:
    inputs: {x: scael}
    uses: toy/evaluate
