"""The 2-DOF hydrogel manipulator of Section 2.2: kinematics, model preset, signals, tracking,
payload transport."""
