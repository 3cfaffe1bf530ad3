"""User code: ``module:Class`` references, the files a scenario or sweep runs code from,
and the trust store."""

#: A namespace: import the modules (``from cosim.code import ...``).
__all__: list[str] = []
