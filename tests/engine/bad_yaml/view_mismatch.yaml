# expect: stage 'double' (typed/double): input 'x' takes a Values artefact, but stage 'names' (typed/labels) output 'names' is a Labels
# expect: connect a stage that produces a Values: numbers
# line: 12
plugin_paths: [../toys/kf_typed]
stages:
  numbers: {uses: typed/make}
  names: {uses: typed/labels}
  through: {uses: typed/untyped, inputs: {x: names}}
  fine: {uses: typed/double, inputs: {x: through}}
  double:
    uses: typed/double
    inputs: {x: names}
