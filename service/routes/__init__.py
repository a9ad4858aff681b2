"""The HTTP routers: thin, each delegating to the pipeline, the workers and the state."""
