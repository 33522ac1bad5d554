"""The conditional GAN of Wu et al. 2021 at run time: bundle, NumPy forward pass, noise, generation."""
