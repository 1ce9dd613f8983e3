"""GPU side: context creation, shader composition, render targets and pass primitives."""
