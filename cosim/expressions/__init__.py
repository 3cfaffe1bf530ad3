"""The expression language of sources and tables: parsing, checking, limits."""

#: A namespace: import the modules (``from cosim.expressions import ...``).
__all__: list[str] = []
