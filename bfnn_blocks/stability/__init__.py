"""The stability checks of Section III: model properties, the barrier function, the Lyapunov derivative
along the fused loop, at sampled states and along trajectories; :mod:`.report` assembles them."""
