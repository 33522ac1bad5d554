"""The conditional GAN of Wu et al. 2021: networks, noise scheduler, bundle, training, generation."""
