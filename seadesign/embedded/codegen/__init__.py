"""C99 export of the discrete controller (see ``emit``)."""
