# rosdep keys cospeech_ros needs that ros/rosdistro does not define (checked against its
# rosdep/base.yaml and rosdep/python.yaml; see docs/rosdep.md). Add this file as a source once:
#   echo "yaml https://raw.githubusercontent.com/<you>/cospeech_ros/main/rosdep/cospeech.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-cospeech.list && rosdep update
# (or `yaml file:///absolute/path/to/rosdep/cospeech.yaml` for a local checkout).
# The keys follow rosdistro's naming rules, so each can be upstreamed unchanged.
espeak-ng:
  arch: [espeak-ng]
  debian: [espeak-ng]
  fedora: [espeak-ng]
  ubuntu: [espeak-ng]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  fedora:
    pip:
      packages: [foxglove-sdk]
  osx:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  fedora:
    pip:
      packages: [mcap-ros2-support]
  osx:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-praat-parselmouth-pip:
  debian:
    pip:
      packages: [praat-parselmouth]
  fedora:
    pip:
      packages: [praat-parselmouth]
  osx:
    pip:
      packages: [praat-parselmouth]
  ubuntu:
    pip:
      packages: [praat-parselmouth]
python3-safetensors-pip:
  debian:
    pip:
      packages: [safetensors]
  fedora:
    pip:
      packages: [safetensors]
  osx:
    pip:
      packages: [safetensors]
  ubuntu:
    pip:
      packages: [safetensors]
python3-threadpoolctl:
  arch: [python-threadpoolctl]
  debian: [python3-threadpoolctl]
  fedora: [python3-threadpoolctl]
  ubuntu: [python3-threadpoolctl]
