# Ray cluster launcher config for running the benchmark suite on AWS (`ray up`), Ray 2.60.
#
#   ray up benchmarks/cluster/aws.yaml                       # from the repository root: it uploads the checkout
#   ray exec benchmarks/cluster/aws.yaml \
#       'cd ~/rllib-factored && rllib benchmark all --preset paper --address auto --storage-path ~/results'
#   ray rsync-down benchmarks/cluster/aws.yaml ~/results ./results     # then rllib_factored.results.analysis on ./results
#   ray down benchmarks/cluster/aws.yaml
#
# Tune puts one trial per CPU bundle (PPO: 1 + num_env_runners CPUs), so workers scale with the sweep's size.
cluster_name: rllib-factored
max_workers: 16
idle_timeout_minutes: 10

provider:
  type: aws
  region: us-west-2
  cache_stopped_nodes: false

auth:
  ssh_user: ubuntu

available_node_types:
  head:
    resources: {}
    node_config:
      InstanceType: m6i.2xlarge        # 8 vCPUs: the driver and a few trials
      ImageId: latest_dlami
  cpu_worker:
    min_workers: 0
    max_workers: 16
    resources: {}
    node_config:
      InstanceType: c6i.8xlarge        # 32 vCPUs; the models are small, CPUs suffice
      ImageId: latest_dlami

head_node_type: head

file_mounts:
  ~/rllib-factored: .

setup_commands:
  - pip install -q "torch>=2.2" && pip install -q -e ~/rllib-factored

head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --autoscaling-config=~/ray_bootstrap_config.yaml --dashboard-host=0.0.0.0

worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379
