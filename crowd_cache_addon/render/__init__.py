"""The renderer: shader assembly, one resource description for both backends, the GPU resource owner."""
