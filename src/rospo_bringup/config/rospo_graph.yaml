graph:
  agents: [1, 2, 3, 4]
  edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
