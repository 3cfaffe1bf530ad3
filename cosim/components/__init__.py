"""The component protocol and the Python components: the base class, kernels, sampled
controllers, sources, signal labels, the mock."""

#: A namespace: import the modules (``from cosim.components import ...``).
__all__: list[str] = []
