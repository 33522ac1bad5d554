"""The conditional GAN's networks in PyTorch, their training (Algorithm 2) and the authors' checkpoint."""
