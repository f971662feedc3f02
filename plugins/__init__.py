"""Built-in plugins. Each registers through an entry point in pyproject.toml, as any third-party plugin would."""
