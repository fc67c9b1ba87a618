import jax

# float64 for every test, whatever the import order (jaxtrack also enables it on import).
jax.config.update("jax_enable_x64", True)
