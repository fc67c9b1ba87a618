"""Sub-commands of the jaxtrack CLI (one module each)."""
