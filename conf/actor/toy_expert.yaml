name: toy_expert
horizon: 8
