"""Training and evaluation of the cospeech_ros models (Wu et al., Electronics 2021).

Also the synthetic co-speech benchmark they learn from. PyTorch and scikit-learn live here only.
"""
