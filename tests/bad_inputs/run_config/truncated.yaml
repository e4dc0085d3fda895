scenario: configs/vehicles.yaml
init: 0
iterations: 1
br: grad
seed: 0
averaging: uniform
epochs: 2
lr: 0.001
restarts: 1
warm_shid