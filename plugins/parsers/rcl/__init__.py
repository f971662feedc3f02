"""RCL: the language English route directions are parsed into, and (later) the learned parser."""
