supply:
  kind: load_sensing
  load_sensing: {margin: 5.0e+6}
