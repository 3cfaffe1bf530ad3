"""Process plumbing every layer may use: the start-up signal handlers, the crash record in
shared memory (breadcrumbs), ending with the parent process."""

#: A namespace: import the modules (``from cosim.process import ...``).
__all__: list[str] = []
