"""The product's stage types, one module each (thin: orchestrate, validate, call libraries).

REGISTRY maps a stage type (as written in pipelines/*.yaml) to 'module:Class'; modules are
imported only when a pipeline uses them.
"""

REGISTRY: dict[str, str] = {}
