# Generated list of bad inputs; see test_bad_inputs.py for the fields.
- id: csv-header_only
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/header_only.csv
  expect:
  - csv/header_only.csv
  - only a header row
  exit:
  - 1
- id: csv-empty
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/empty.csv
  expect:
  - csv/empty.csv
  - empty file
  exit:
  - 1
- id: csv-blank_lines
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/blank_lines.csv
  expect:
  - csv/blank_lines.csv
  - empty file
  exit:
  - 1
- id: csv-missing_py
  argv:
  - monitor
  - traces_ok/p.stl
  - csv/missing_py.csv
  expect:
  - csv/missing_py.csv
  - no column p[1] or p.y
  exit:
  - 1
- id: csv-missing_x
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/missing_x.csv
  expect:
  - traces_ok/g.stl
  - unknown name 'x'
  exit:
  - 1
- id: csv-not_a_number
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/not_a_number.csv
  expect:
  - csv/not_a_number.csv
  - ':3: column ''x'''
  exit:
  - 1
- id: csv-nan_cell
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/nan_cell.csv
  expect:
  - csv/nan_cell.csv
  - ':3: column ''x'' is not finite'
  exit:
  - 1
- id: csv-inf_cell
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/inf_cell.csv
  expect:
  - csv/inf_cell.csv
  - ':3: column ''x'' is not finite'
  exit:
  - 1
- id: csv-ragged_row
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/ragged_row.csv
  expect:
  - csv/ragged_row.csv
  - ':3: 3 values'
  exit:
  - 1
- id: csv-short_row
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/short_row.csv
  expect:
  - csv/short_row.csv
  - ':3: 1 values'
  exit:
  - 1
- id: csv-duplicate_header
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/duplicate_header.csv
  expect:
  - csv/duplicate_header.csv
  - ':1: duplicate column name ''x'''
  exit:
  - 1
- id: csv-blank_header
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/blank_header.csv
  expect:
  - csv/blank_header.csv
  - ':1: column 2 of the header has no name'
  exit:
  - 1
- id: csv-uneven_time
  argv:
  - monitor
  - traces_ok/g_seconds.stl
  - csv/uneven_time.csv
  expect:
  - csv/uneven_time.csv
  - not evenly spaced
  exit:
  - 1
- id: csv-time_backwards
  argv:
  - monitor
  - traces_ok/g_seconds.stl
  - csv/time_backwards.csv
  expect:
  - csv/time_backwards.csv
  - does not increase
  exit:
  - 1
- id: csv-too_short
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/too_short.csv
  expect:
  - csv/too_short.csv
  - 2 samples, but the formula needs 3
  exit:
  - 1
- id: csv-quote_unclosed
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/quote_unclosed.csv
  expect:
  - csv/quote_unclosed.csv
  - csv
  exit:
  - 1
- id: csv-latin1
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/latin1.csv
  expect:
  - csv/latin1.csv
  - not UTF-8
  - byte offset 7
  exit:
  - 1
- id: csv-binary
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/binary.csv
  expect:
  - csv/binary.csv
  exit:
  - 1
- id: csv-nan-robustness
  argv:
  - monitor
  - traces_ok/ratio.stl
  - csv/zero_div.csv
  expect:
  - csv/zero_div.csv
  - NaN
  exit:
  - 1
- id: csv-negative-power
  argv:
  - monitor
  - traces_ok/pow.stl
  - csv/negative_base.csv
  expect:
  - csv/negative_base.csv
  - NaN
  exit:
  - 1
- id: csv-missing-file
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/nope.csv
  expect:
  - csv/nope.csv
  - no such file
  exit:
  - 1
- id: csv-directory
  argv:
  - monitor
  - traces_ok/g.stl
  - csv
  expect:
  - csv
  - directory
  exit:
  - 1
- id: csv-bom-is-fine
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/bom.csv
  - --json
  expect:
  - '"robustness": 0.0'
  - '"satisfied": true'
  exit:
  - 0
- id: csv-uneven-time-steps-is-fine
  argv:
  - monitor
  - traces_ok/g.stl
  - csv/uneven_time.csv
  - --json
  expect:
  - '"robustness": 0.5'
  exit:
  - 0
- id: robustness-zero-verdict
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  expect:
  - 'yes'
  - robustness 0
  exit:
  - 0
- id: monitor-binary-spec
  argv:
  - monitor
  - specs/binary.stl
  - traces_ok/ok.csv
  expect:
  - specs/binary.stl
  - not UTF-8
  - byte offset
  exit:
  - 1
  subprocess: true
- id: monitor-latin1-spec
  argv:
  - monitor
  - specs/latin1.stl
  - traces_ok/ok.csv
  expect:
  - specs/latin1.stl
  - not UTF-8
  exit:
  - 1
- id: monitor-missing-spec
  argv:
  - monitor
  - nope.stl
  - traces_ok/ok.csv
  expect:
  - nope.stl
  - no such spec file
  exit:
  - 1
- id: monitor-spec-directory
  argv:
  - monitor
  - specs
  - traces_ok/ok.csv
  expect:
  - specs
  - directory
  exit:
  - 1
- id: monitor-sound-long-window
  argv:
  - monitor
  - traces_ok/long.stl
  - LONG_CSV
  - --semantics
  - sound
  expect:
  - traces_ok/long.stl
  - GB
  - classical
  exit:
  - 1
  make: long_csv
- id: monitor-sound-long-until
  argv:
  - monitor
  - traces_ok/long_until.stl
  - LONG_CSV
  - --semantics
  - sound
  expect:
  - traces_ok/long_until.stl
  - GB
  exit:
  - 1
  make: long_csv
- id: monitor--nu=0
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --nu
  - '0'
  - --semantics
  - sound
  expect:
  - --nu
  - nu
  exit:
  - 1
- id: monitor--nu=-5
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --nu
  - '-5'
  - --semantics
  - sound
  expect:
  - --nu
  - nu
  exit:
  - 1
- id: monitor--nu=nan
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --nu
  - nan
  - --semantics
  - sound
  expect:
  - --nu
  - nu
  exit:
  - 1
- id: monitor--nu=inf
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --nu
  - inf
  - --semantics
  - sound
  expect:
  - --nu
  - nu
  exit:
  - 1
- id: monitor--temperature=0
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --temperature
  - '0'
  - --semantics
  - lse
  expect:
  - --temperature
  - temperature
  exit:
  - 1
- id: monitor--temperature=-1
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --temperature
  - '-1'
  - --semantics
  - lse
  expect:
  - --temperature
  - temperature
  exit:
  - 1
- id: monitor--temperature=nan
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --temperature
  - nan
  - --semantics
  - lse
  expect:
  - --temperature
  - temperature
  exit:
  - 1
- id: monitor--dt=0
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --dt
  - '0'
  expect:
  - dt
  - dt
  exit:
  - 1
- id: monitor--dt=nan
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --dt
  - nan
  expect:
  - dt
  - dt
  exit:
  - 1
- id: monitor--dt=-0.1
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --dt
  - '-0.1'
  expect:
  - dt
  - dt
  exit:
  - 1
- id: monitor--dt=inf
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --dt
  - inf
  expect:
  - dt
  - dt
  exit:
  - 1
- id: check--dt=0
  argv:
  - check
  - traces_ok/g.stl
  - --dt
  - '0'
  expect:
  - traces_ok/g.stl
  - dt
  exit:
  - 1
- id: check--dt=nan
  argv:
  - check
  - traces_ok/g.stl
  - --dt
  - nan
  expect:
  - traces_ok/g.stl
  - dt
  exit:
  - 1
- id: monitor-bad-semantics
  argv:
  - monitor
  - traces_ok/g.stl
  - traces_ok/ok.csv
  - --semantics
  - fuzzy
  expect:
  - fuzzy
  exit:
  - 2
- id: check-1MB-spec
  argv:
  - check
  - BIG_SPEC_1MB
  expect:
  - big_1MB.stl
  - characters long
  exit:
  - 1
  make: big_spec
- id: check-10MB-spec
  argv:
  - check
  - BIG_SPEC_10MB
  expect:
  - big_10MB.stl
  - larger than
  exit:
  - 1
  make: big_spec
- id: check-no-such-robot
  argv:
  - check
  - traces_ok/g.stl
  - --robot
  - no_such_robot
  expect:
  - no_such_robot
  exit:
  - 1
- id: check-missing-spec
  argv:
  - check
  - nope.stl
  expect:
  - nope.stl
  - no such spec file
  exit:
  - 1
  subprocess: true
- id: robot-dt_nan
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_nan.yaml
  expect:
  - robots/dt_nan.yaml
  - dt
  exit:
  - 1
- id: robot-dt_inf
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_inf.yaml
  expect:
  - robots/dt_inf.yaml
  - dt
  exit:
  - 1
- id: robot-dt_zero
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_zero.yaml
  expect:
  - robots/dt_zero.yaml
  - dt
  exit:
  - 1
- id: robot-dt_negative
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_negative.yaml
  expect:
  - robots/dt_negative.yaml
  - dt
  exit:
  - 1
- id: robot-dt_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_text.yaml
  expect:
  - robots/dt_text.yaml
  - dt
  exit:
  - 1
- id: robot-dt_missing
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dt_missing.yaml
  expect:
  - robots/dt_missing.yaml
  - dt
  exit:
  - 1
- id: robot-run_steps_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/run_steps_text.yaml
  expect:
  - robots/run_steps_text.yaml
  - run_steps
  exit:
  - 1
- id: robot-run_steps_negative
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/run_steps_negative.yaml
  expect:
  - robots/run_steps_negative.yaml
  - run_steps
  exit:
  - 1
- id: robot-substeps_huge
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/substeps_huge.yaml
  expect:
  - robots/substeps_huge.yaml
  - substeps
  exit:
  - 1
- id: robot-substeps_int_huge
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/substeps_int_huge.yaml
  expect:
  - robots/substeps_int_huge.yaml
  - substeps
  - '10000'
  exit:
  - 1
- id: robot-substeps_zero
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/substeps_zero.yaml
  expect:
  - robots/substeps_zero.yaml
  - substeps
  exit:
  - 1
- id: robot-substeps_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/substeps_text.yaml
  expect:
  - robots/substeps_text.yaml
  - substeps
  exit:
  - 1
- id: robot-control_nan
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/control_nan.yaml
  expect:
  - robots/control_nan.yaml
  - v
  exit:
  - 1
- id: robot-control_inf
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/control_inf.yaml
  expect:
  - robots/control_inf.yaml
  - v
  exit:
  - 1
- id: robot-control_reversed
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/control_reversed.yaml
  expect:
  - robots/control_reversed.yaml
  - v
  exit:
  - 1
- id: robot-control_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/control_text.yaml
  expect:
  - robots/control_text.yaml
  - v
  exit:
  - 1
- id: robot-init_empty
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/init_empty.yaml
  expect:
  - robots/init_empty.yaml
  - init
  exit:
  - 1
- id: robot-init_missing
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/init_missing.yaml
  expect:
  - robots/init_missing.yaml
  - init
  exit:
  - 1
- id: robot-latin1
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/latin1.yaml
  expect:
  - robots/latin1.yaml
  - UTF-8
  exit:
  - 1
- id: robot-yaml_syntax
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/yaml_syntax.yaml
  expect:
  - robots/yaml_syntax.yaml
  - ''
  exit:
  - 1
- id: robot-python_tag
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/python_tag.yaml
  expect:
  - robots/python_tag.yaml
  - ''
  exit:
  - 1
- id: robot-not_a_mapping
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/not_a_mapping.yaml
  expect:
  - robots/not_a_mapping.yaml
  - ''
  exit:
  - 1
- id: robot-empty_file
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/empty_file.yaml
  expect:
  - robots/empty_file.yaml
  - ''
  exit:
  - 1
- id: robot-unknown_system
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/unknown_system.yaml
  expect:
  - robots/unknown_system.yaml
  - system
  exit:
  - 1
- id: robot-state_not_list
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/state_not_list.yaml
  expect:
  - robots/state_not_list.yaml
  - state
  exit:
  - 1
- id: robot-signal_unknown_state
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/signal_unknown_state.yaml
  expect:
  - robots/signal_unknown_state.yaml
  - p
  exit:
  - 1
- id: robot-region_nan
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/region_nan.yaml
  expect:
  - robots/region_nan.yaml
  - obs
  exit:
  - 1
- id: robot-arena_inf
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/arena_inf.yaml
  expect:
  - robots/arena_inf.yaml
  - arena
  exit:
  - 1
- id: robot-binary
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/binary.yaml
  expect:
  - robots/binary.yaml
  - ''
  exit:
  - 1
- id: robot-dup_key
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dup_key.yaml
  expect:
  - robots/dup_key.yaml
  - dt
  - given twice
  exit:
  - 1
- id: robot-dup_control
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/dup_control.yaml
  expect:
  - robots/dup_control.yaml
  - controls.v
  - given twice
  exit:
  - 1
- id: robot-alias_recursive
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/alias_recursive.yaml
  expect:
  - robots/alias_recursive.yaml
  - params.again
  - recursive
  exit:
  - 1
- id: robot-alias_bomb
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/alias_bomb.yaml
  expect:
  - robots/alias_bomb.yaml
  - params
  exit:
  - 1
- id: robot-name_list
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/name_list.yaml
  expect:
  - robots/name_list.yaml
  - name
  - expected a text
  exit:
  - 1
- id: robot-structure_unknown
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/structure_unknown.yaml
  expect:
  - robots/structure_unknown.yaml
  - structure.cossin
  exit:
  - 1
- id: robot-signal_name_number
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/signal_name_number.yaml
  expect:
  - robots/signal_name_number.yaml
  - signals.7
  - not a name
  exit:
  - 1
- id: robot-start_region_list
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/start_region_list.yaml
  expect:
  - robots/start_region_list.yaml
  - init.robots[0].region
  exit:
  - 1
- id: robot-min_separation_huge
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/min_separation_huge.yaml
  expect:
  - robots/min_separation_huge.yaml
  - init.min_separation
  - cannot place 2 robots 1000.0 m apart
  exit:
  - 1
- id: robot-point_mass_init_empty
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/point_mass_init_empty.yaml
  expect:
  - robots/point_mass_init_empty.yaml
  - init
  - expected {low
  exit:
  - 1
- id: robot-arm_camera_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/arm_camera_text.yaml
  expect:
  - robots/arm_camera_text.yaml
  - scene.camera.distance
  exit:
  - 1
- id: robot-arm_collide_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/arm_collide_text.yaml
  expect:
  - robots/arm_collide_text.yaml
  - scene.boxes[0].collide
  exit:
  - 1
- id: robot-arm_offset_number
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/arm_offset_number.yaml
  expect:
  - robots/arm_offset_number.yaml
  - signals.p
  - 'offset: expected a list of 3 numbers'
  exit:
  - 1
- id: robot-arm_hold_outside_limits
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/arm_hold_outside_limits.yaml
  expect:
  - robots/arm_hold_outside_limits.yaml
  - params.hold.panda_finger_joint1
  - outside
  exit:
  - 1
- id: robot-urdf_limit_text
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_limit_text.yaml
  expect:
  - robots/urdf_limit_text.yaml
  - urdf
  - not a number
  exit:
  - 1
- id: robot-urdf_ghost_link
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_ghost_link.yaml
  expect:
  - robots/urdf_ghost_link.yaml
  - urdf
  - '''ghost'''
  exit:
  - 1
- id: robot-urdf_link_twice
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_link_twice.yaml
  expect:
  - robots/urdf_link_twice.yaml
  - urdf
  - defined twice
  exit:
  - 1
- id: robot-urdf_no_limit
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_no_limit.yaml
  expect:
  - robots/urdf_no_limit.yaml
  - urdf
  - needs <limit
  exit:
  - 1
- id: robot-urdf_no_joint
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_no_joint.yaml
  expect:
  - robots/urdf_no_joint.yaml
  - urdf
  - no movable joint
  exit:
  - 1
- id: robot-urdf_mass_negative
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_mass_negative.yaml
  expect:
  - robots/urdf_mass_negative.yaml
  - urdf
  - must be >= 0
  exit:
  - 1
- id: robot-urdf_inertia_nan
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_inertia_nan.yaml
  expect:
  - robots/urdf_inertia_nan.yaml
  - urdf
  - finite numbers
  exit:
  - 1
- id: robot-urdf_origin_inf
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_origin_inf.yaml
  expect:
  - robots/urdf_origin_inf.yaml
  - urdf
  - finite numbers
  exit:
  - 1
- id: robot-urdf_joint_unnamed
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots/urdf_joint_unnamed.yaml
  expect:
  - robots/urdf_joint_unnamed.yaml
  - urdf
  - without a name
  exit:
  - 1
- id: robot-directory
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - robots
  expect:
  - robots
  - directory
  exit:
  - 1
- id: robot-traversal-name
  argv:
  - check
  - traces_ok/p.stl
  - --robot
  - ../../../etc/passwd
  expect:
  - passwd
  exit:
  - 1
- id: run-state_list
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - state.json
  exit:
  - 1
  run:
    path: state.json
    content: '[]'
- id: run-state_object
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - state.json
  exit:
  - 1
  run:
    path: state.json
    content: '{}'
- id: run-state_garbage
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - state.json
  exit:
  - 1
  run:
    path: state.json
    content: '{not json'
- id: run-state_missing
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - state.json
  exit:
  - 1
  run:
    path: state.json
    content: null
- id: run-config_garbage
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - config.yaml
  exit:
  - 1
  run:
    path: config.yaml
    content: 'train: [unclosed'
- id: run-config_version
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - format
  exit:
  - 1
  run:
    path: config.yaml
    content: 'format_version: 99

      '
- id: run-spec_missing
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - spec.stl
  exit:
  - 1
  run:
    path: spec.stl
    content: null
- id: run-spec_binary
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - spec.stl
  exit:
  - 1
  run:
    path: spec.stl
    content: BINARY
- id: run-robot_missing
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - robot.yaml
  exit:
  - 1
  run:
    path: robot.yaml
    content: null
- id: run-npz_truncated
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - run-00000.npz
  exit:
  - 1
  run:
    path: data/run-00000.npz
    content: TRUNCATE
- id: run-npz_garbage
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - run-00001.npz
  exit:
  - 1
  run:
    path: data/run-00001.npz
    content: this is not a zip file
- id: run-policy_garbage
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - policy.pt
  exit:
  - 1
  run:
    path: cycles/001/policy.pt
    content: not a checkpoint
- id: run-model_truncated
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - model.pt
  exit:
  - 1
  run:
    path: cycles/001/model.pt
    content: TRUNCATE
- id: run-metrics_symlink
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - metrics.jsonl
  exit:
  - 1
  run:
    path: metrics.jsonl
    content: SYMLINK
- id: run-cycle_symlink
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - RUN
  - '002'
  exit:
  - 1
  run:
    path: cycles/002
    content: SYMLINK
- id: run-eval-state_list
  argv:
  - eval
  - RUN
  expect:
  - RUN
  - state.json
  exit:
  - 1
  run:
    path: state.json
    content: '[]'
- id: run-report-npz_truncated
  argv:
  - report
  - RUN
  expect:
  - RUN
  exit:
  - 0
  - 1
  run:
    path: data/run-00000.npz
    content: TRUNCATE
- id: run-eval-policy_garbage
  argv:
  - eval
  - RUN
  expect:
  - policy.pt
  exit:
  - 1
  run:
    path: cycles/001/policy.pt
    content: not a checkpoint
- id: run-eval-policy_pickle
  argv:
  - eval
  - RUN
  expect:
  - policy.pt
  - not written by stlctl
  exit:
  - 1
  absent:
  - weights_only
  run:
    path: cycles/001/policy.pt
    content: PICKLE
- id: run-resume-model_pickle
  argv:
  - train
  - --resume
  - RUN
  - --cycles
  - '2'
  expect:
  - model.pt
  - not written by stlctl
  exit:
  - 1
  absent:
  - weights_only
  run:
    path: cycles/001/model.pt
    content: PICKLE
- id: run-not-a-run
  argv:
  - train
  - --resume
  - csv
  expect:
  - csv
  - incomplete
  exit:
  - 1
- id: run-nonexistent
  argv:
  - train
  - --resume
  - no_such_run
  expect:
  - no_such_run
  exit:
  - 1
- id: run-eval-nonexistent
  argv:
  - eval
  - no_such_run
  expect:
  - no_such_run
  exit:
  - 1
- id: run-a-file
  argv:
  - eval
  - traces_ok/ok.csv
  expect:
  - traces_ok/ok.csv
  exit:
  - 1
- id: train--set cbf.solver_options=[[verbose,maybe]]
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - cbf.solver_options=[[verbose,maybe]]
  expect:
  - cbf.solver_options
  exit:
  - 1
- id: train--set cycles=0
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - cycles=0
  expect:
  - cycles
  exit:
  - 1
- id: train--set cycles=-1
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - cycles=-1
  expect:
  - cycles
  exit:
  - 1
- id: train--set no_such_key=1
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - no_such_key=1
  expect:
  - no_such_key
  exit:
  - 1
- id: train--set model.lr=abc
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - model.lr=abc
  expect:
  - model.lr
  exit:
  - 1
- id: train--set model.lr=nan
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - model.lr=nan
  expect:
  - model.lr
  exit:
  - 1
- id: train--set model.lr=-1
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - model.lr=-1
  expect:
  - model.lr
  exit:
  - 1
- id: train--set eval_episodes=0
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - eval_episodes=0
  expect:
  - eval_episodes
  exit:
  - 1
- id: train--set improve.n_rollouts=0
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - improve.n_rollouts=0
  expect:
  - improve.n_rollouts
  exit:
  - 1
- id: train--set seed=1.5
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - seed=1.5
  expect:
  - seed
  exit:
  - 1
- id: train--set model.hidden=[0]
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - model.hidden=[0]
  expect:
  - model.hidden
  exit:
  - 1
- id: train--set cbf.solver_options=3
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - cbf.solver_options=3
  expect:
  - cbf.solver_options
  exit:
  - 1
- id: train--set noequals
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --cycles
  - '1'
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --set
  - noequals
  expect:
  - noequals
  exit:
  - 1
- id: train-seed-text
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --seed
  - x
  expect:
  - seed
  exit:
  - 2
- id: train-seed-negative
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --seed
  - '-1'
  expect:
  - seed
  exit:
  - 1
- id: train-preset-unknown
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --preset
  - no_such_preset
  expect:
  - no_such_preset
  exit:
  - 1
- id: train-preset-missing-file
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --preset
  - missing.yaml
  expect:
  - missing.yaml
  exit:
  - 1
- id: train-cycles-zero
  argv:
  - train
  - traces_ok/p.stl
  - --robot
  - unicycle
  - --run
  - RUNS/new
  - --set
  - n_init_runs=3
  - --set
  - runs_per_cycle=2
  - --set
  - eval_episodes=2
  - --set
  - eval_workers=1
  - --set
  - model.hidden=[16]
  - --set
  - model.max_epochs=3
  - --set
  - policy.layers=1
  - --set
  - policy.width=8
  - --set
  - improve.n_rollouts=4
  - --set
  - improve.max_iterations=2
  - --set
  - improve.min_iterations=1
  - --set
  - improve.val_size=4
  - --cycles
  - '0'
  expect:
  - cycles
  exit:
  - 1
- id: train-resume-with-seed
  argv:
  - train
  - --resume
  - RUN
  - --seed
  - '3'
  expect:
  - --seed
  exit:
  - 1
  run:
    path: null
    content: null
- id: eval-episodes-zero
  argv:
  - eval
  - RUN
  - --episodes
  - '0'
  expect:
  - episodes
  exit:
  - 1
  run:
    path: null
    content: null
- id: eval-episodes-negative
  argv:
  - eval
  - RUN
  - --episodes
  - '-3'
  expect:
  - episodes
  exit:
  - 1
  run:
    path: null
    content: null
- id: eval-workers-negative
  argv:
  - eval
  - RUN
  - --workers
  - '-1'
  expect:
  - workers
  exit:
  - 1
  run:
    path: null
    content: null
- id: eval-cycle-missing
  argv:
  - eval
  - RUN
  - --cycle
  - '7'
  expect:
  - '7'
  exit:
  - 1
  run:
    path: null
    content: null
- id: settings-bad-set
  argv:
  - settings
  - --set
  - cbf.solver_options=[[verbose,maybe]]
  expect:
  - cbf.solver_options
  exit:
  - 1
- id: settings-bad-robot
  argv:
  - settings
  - --robot
  - robots/dt_nan.yaml
  expect:
  - robots/dt_nan.yaml
  - dt
  exit:
  - 1
