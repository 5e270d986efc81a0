# No logger (metrics are still printed in the final summary).
