"""FMU components: the FMI adapters (Co-Simulation, Model Exchange), model descriptions,
port types and process isolation."""

#: A namespace: import the modules (``from cosim.fmi import ...``).
__all__: list[str] = []
