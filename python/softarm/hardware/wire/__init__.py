"""Wire codecs: bytes in, typed messages out, no sockets, ports or threads.

``cobs`` and ``crc`` frame the board's serial line, ``board_frames`` is the board protocol
(messages, payloads, streaming decoder), ``natnet_codec`` packs and parses NatNet packets.
"""
