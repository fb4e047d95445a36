"""Device drivers: one per device kind, speaking its wire protocol over a port or socket.

``natnet_client`` (Motive), ``pwm_board`` (Mega + PCA9685), ``pressure`` (regulators through
the board), ``camera`` (marker tracker), ``loadcell`` (PhidgetBridge). The same driver talks to a
real device or to its simulated twin in :mod:`softarm.hardware.sim`.
"""
