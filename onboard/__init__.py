"""The robot-computer daemon: verify a signed, certified gait and run it over SocketCAN.

Dependency-light by contract: numpy, pydantic, cryptography, python-can and ``shared`` only.
Nothing here imports a simulator or a learning library (enforced by import-linter and a test).
"""
