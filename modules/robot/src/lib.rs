//! The simulated robot (7-DOF arm, hand, head, objects) behind a driver interface, and its skills.
