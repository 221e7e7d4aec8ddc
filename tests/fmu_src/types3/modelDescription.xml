<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="types3" instantiationToken="{6f1c1a52-3c55-4c3b-9d6b-1b0f3a2e7a31}"
  description="legcosim test FMU: every FMI 3.0 variable type, an alias, an array sized by a structural parameter, a start value of an exact output, and a terminate request"
  generationTool="hand-written (legcosim tests/fmu_src)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="types3" canHandleVariableCommunicationStepSize="true"
    hasEventMode="false" providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Mode">
      <Item name="add" value="1" description="integrate u"/>
      <Item name="sub" value="2" description="integrate -u"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3" min="1" max="16" description="length of u and y"/>
    <Float32 name="gain" valueReference="2" causality="parameter" variability="fixed" start="2"/>
    <Enumeration name="mode" valueReference="3" declaredType="Mode" causality="parameter" variability="fixed" start="1"/>
    <String name="label" valueReference="4" causality="parameter" variability="fixed"><Start value="abc"/></String>
    <Binary name="blob" valueReference="5" causality="parameter" variability="fixed"><Start value="0102"/></Binary>
    <Float64 name="drop" valueReference="6" causality="parameter" variability="fixed" start="1" unit="m/s" description="fall rate of h"/>
    <Int8 name="on_zero" valueReference="7" causality="parameter" variability="fixed" start="0" description="what h reaching 0 does: 0 terminateSimulation, 1 Discard, 2 earlyReturn without terminateSimulation"/>
    <Float64 name="u" valueReference="10" causality="input" start="0"><Dimension valueReference="1"/></Float64>
    <Int8 name="i8" valueReference="11" causality="input" variability="discrete" start="0"/>
    <UInt8 name="u8" valueReference="12" causality="input" variability="discrete" start="0"/>
    <Int16 name="i16" valueReference="13" causality="input" variability="discrete" start="0"/>
    <UInt16 name="u16" valueReference="14" causality="input" variability="discrete" start="0"/>
    <Int32 name="i32" valueReference="15" causality="input" variability="discrete" start="0"/>
    <UInt32 name="u32" valueReference="16" causality="input" variability="discrete" start="0"/>
    <Int64 name="i64" valueReference="17" causality="input" variability="discrete" start="0"/>
    <UInt64 name="u64" valueReference="18" causality="input" variability="discrete" start="0"/>
    <Boolean name="b" valueReference="19" causality="input" variability="discrete" start="false"/>
    <Enumeration name="e" valueReference="20" declaredType="Mode" causality="input" variability="discrete" start="1"/>
    <Float32 name="f" valueReference="21" causality="input" start="0"/>
    <Float64 name="y" valueReference="30" causality="output"><Dimension valueReference="1"/></Float64>
    <Int64 name="total" valueReference="31" causality="output" variability="discrete"/>
    <UInt64 name="count" valueReference="32" causality="output" variability="discrete"/>
    <Boolean name="nb" valueReference="33" causality="output" variability="discrete"/>
    <Enumeration name="e_out" valueReference="34" declaredType="Mode" causality="output" variability="discrete"/>
    <Float32 name="f_out" valueReference="35" causality="output"/>
    <Float64 name="h" valueReference="36" causality="output" initial="exact" start="1" unit="m" description="height, falls at drop until 0, then the FMU asks to stop"><Alias name="height"/></Float64>
    <UInt32 name="info" valueReference="37" causality="output" variability="discrete" description="100 strlen(label) + number of bytes of blob"/>
    <String name="msg" valueReference="38" causality="output" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="30" dependencies=""/>
    <Output valueReference="31" dependencies=""/>
    <Output valueReference="32" dependencies=""/>
    <Output valueReference="33" dependencies=""/>
    <Output valueReference="34" dependencies=""/>
    <Output valueReference="35" dependencies=""/>
    <Output valueReference="36" dependencies=""/>
    <Output valueReference="37" dependencies=""/>
    <Output valueReference="38" dependencies=""/>
    <InitialUnknown valueReference="30"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="35"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="38"/>
  </ModelStructure>
</fmiModelDescription>
