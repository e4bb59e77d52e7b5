"""robotd studio: the figure in 3-D in a browser (viser), choreographed by dragging, live
through the consistency solver (standalone) or on a running daemon (`--attach SOCKET`)."""
