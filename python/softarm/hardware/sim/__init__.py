"""Simulated devices that implement the real protocols (pseudo-terminal, loopback sockets).

``board_sim`` (board firmware), ``regulator`` (pressure dynamics), ``motive_sim`` (Motive
server), ``camera_sim`` (MJPEG camera), ``loadcell_sim`` (bridge).
"""
