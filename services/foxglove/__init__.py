"""Live view in Foxglove: goanav messages in Foxglove well-known schemas (core) and a
foxglove-sdk WebSocket server fed from the Bus (shell)."""
