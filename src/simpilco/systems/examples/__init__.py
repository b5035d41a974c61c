"""Systems written as a user writes one: a :class:`~simpilco.systems.UserSystem` factory
each, from the public API only (``simpilco learn --system cartpole-rig``).

They are what the ``user`` benchmark suite learns, so that what users meet with their own
systems keeps working:

* :mod:`~simpilco.systems.examples.cartpole_rig`: a NumPy cart-pole "rig" with Coulomb
  friction on the cart and an actuator delay, against a frictionless, delay-free model;
* :mod:`~simpilco.systems.examples.mountain_car`: Gymnasium's ``MountainCarContinuous-v0``,
  which ends the episode at its goal, with a wrong hill coefficient in the model and a
  state of very different scales (position of order 1, velocity of order 0.05), time in
  environment steps.
"""
