"""One router module per resource; api.main.ROUTERS lists them."""
