# rosdep keys for the PyPI libraries package.xml names, for a Jazzy workspace whose rosdep sources do not
# define them. Register once:
#   echo "yaml file://$PWD/rosdep/moto_vib_ros.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-moto-vib.list
#   rosdep update
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  fedora:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
