# robogp bench kinematics --quick: 2 chains, the UR10 through the ideal camera, about a minute
chains: 2
train_samples: 600
ur10_samples: [300, 600]
fk_test: 200
fk_restarts: 0
targets: 2
camera: ideal
camera_check_frames: 6
