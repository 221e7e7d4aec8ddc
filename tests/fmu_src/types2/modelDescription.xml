<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="types2" guid="{0b8e3f2a-5d1c-4a6e-8f3b-2c7d9e1a4b56}"
  description="legcosim test FMU: every FMI 2.0 variable type, a start value of an exact output, and a stop request (Discard + fmi2Terminated)"
  generationTool="hand-written (legcosim tests/fmu_src)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="types2" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="add" value="1"/>
        <Item name="sub" value="2"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed"><Integer start="2"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="3" causality="parameter" variability="fixed"><String start="abc"/></ScalarVariable>
    <ScalarVariable name="drop" valueReference="4" causality="parameter" variability="fixed"><Real start="1" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="5" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="6" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="7" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="8" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="acc" valueReference="9" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="count" valueReference="10" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="nb" valueReference="11" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="e_out" valueReference="12" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Mode"/></ScalarVariable>
    <ScalarVariable name="info" valueReference="13" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="h" valueReference="14" causality="output" variability="continuous" initial="exact" description="height, falls at drop until 0, then the FMU asks to stop"><Real start="1" unit="m"/></ScalarVariable>
    <ScalarVariable name="msg" valueReference="15" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
    <ScalarVariable name="ask_stop" valueReference="16" causality="parameter" variability="fixed" description="when h reaches 0: true asks to stop (Discard and fmi2Terminated), false only discards the step"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="16"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
