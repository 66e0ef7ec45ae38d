<?xml version="1.0" ?>
<argos-configuration>
  <framework>
    <system threads="0"/>
    <experiment length="0" ticks_per_second="16" random_seed="937568679"/>
  </framework>
  <controllers>
    <CPFA_controller id="CPFA" library="/tmp/argos/cpfa/source/CPFA/libCPFA_controller">
      <actuators><differential_steering implementation="default"/></actuators>
      <sensors>
        <footbot_proximity implementation="default" show_rays="false"/>
        <positioning implementation="default"/>
        <footbot_motor_ground implementation="rot_z_only"/>
      </sensors>
      <params>
        <settings TargetDistanceTolerance="0.05" TargetAngleTolerance="0.1"
                  FoodDistanceTolerance="0.13" NestDistanceTolerance="0.05"
                  NestAngleTolerance="0.1" SearchStepSize="0.08"
                  RobotForwardSpeed="16.0" RobotRotationSpeed="8.0"
                  DestinationNoiseStdev="0.0" PositionNoiseStdev="0.0" ResultsDirectoryPath="results/"/>
      </params>
    </CPFA_controller>
  </controllers>
  <loop_functions library="/tmp/argos/loop/libforage_layout_loop_functions" label="forage_layout_loop_functions">
    <layout file="/tmp/argos-small/6307656568864824683/layout.txt" out="/tmp/argos-small/6307656568864824683/deliveries.json"/>
    <CPFA ProbabilityOfSwitchingToSearching="0.504" ProbabilityOfReturningToNest="0.001"
          UninformedSearchVariation="7.0" RateOfInformedSearchDecay="0.28"
          RateOfSiteFidelity="4.27" RateOfLayingPheromone="3.75"
          RateOfPheromoneDecay="0.03" PrintFinalScore="0"/>
    <settings MaxSimTimeInSeconds="3000" MaxSimCounter="1" VariableFoodPlacement="0"
              OutputData="0" DrawDensityRate="4" DrawIDs="0" DrawTrails="0" DrawTargetRays="0"
              FoodDistribution="0" FoodItemCount="6" NumberOfClusters="4" ClusterWidthX="8"
              ClusterLengthY="8" PowerRank="4" FoodRadius="0.05" NestRadius="0.25"
              NestElevation="0.01"/>
  </loop_functions>
  <arena size="5.0,5.0,1" center="0,0,0.5">
    <floor id="floor" source="loop_functions" pixels_per_meter="10"/>
    <box id="wall0" size="5.0,0.05,0.5" movable="false"><body position="0,2.475,0" orientation="0,0,0"/></box>
    <box id="wall1" size="5.0,0.05,0.5" movable="false"><body position="0,-2.475,0" orientation="0,0,0"/></box>
    <box id="wall2" size="0.05,5.0,0.5" movable="false"><body position="2.475,0,0" orientation="0,0,0"/></box>
    <box id="wall3" size="0.05,5.0,0.5" movable="false"><body position="-2.475,0,0" orientation="0,0,0"/></box>
    <foot-bot id="fb0"><body position="-0.150000,-0.150000,0" orientation="0,0,0"/><controller config="CPFA"/></foot-bot>
    <foot-bot id="fb1"><body position="0.150000,-0.150000,0" orientation="0,0,0"/><controller config="CPFA"/></foot-bot>
    <foot-bot id="fb2"><body position="-0.150000,0.150000,0" orientation="0,0,0"/><controller config="CPFA"/></foot-bot>
    <foot-bot id="fb3"><body position="0.150000,0.150000,0" orientation="0,0,0"/><controller config="CPFA"/></foot-bot>
  </arena>
  <physics_engines><dynamics2d id="dyn2d"/></physics_engines>
  <media/>
  <visualization/>
</argos-configuration>
