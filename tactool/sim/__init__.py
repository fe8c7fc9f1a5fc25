"""PyBullet simulations that produce sessions: the face scan and the tap rig."""
