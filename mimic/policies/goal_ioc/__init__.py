"""Goal prediction by inverse optimal control (thesis ch. 3): soft inverse LQR and MaxEnt IRL on MDPs."""
