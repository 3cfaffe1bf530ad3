"""Running a command: the supervised child, interrupts and timeouts."""

#: A namespace: import the modules (``from cosim.runtime import ...``).
__all__: list[str] = []
